from sb3_rsreinforce.zoo.cli import main

main()
