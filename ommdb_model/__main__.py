from ommdb_model.cli import main

main()
