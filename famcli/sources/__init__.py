"""famcli.sources"""
