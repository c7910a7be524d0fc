from famcli.cli.main import main

main()
