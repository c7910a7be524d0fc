"""famcli.report"""
