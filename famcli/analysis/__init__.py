"""famcli.analysis"""
