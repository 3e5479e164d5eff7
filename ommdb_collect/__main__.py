from ommdb_collect.cli import main

main()
