from ommdb_label.cli import main

main()
