from rsreinforce_experiments.cli import main

main()
