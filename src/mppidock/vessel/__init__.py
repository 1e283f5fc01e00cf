"""mppidock.vessel"""
