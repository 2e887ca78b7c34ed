from sb3_rsreinforce.experiments.cli import main

main()
