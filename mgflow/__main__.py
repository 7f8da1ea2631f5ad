from mgflow.cli import main

main()
