from cmpbench.cli import main

main()
