"""famcli.homing"""
