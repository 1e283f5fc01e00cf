"""mppidock.sensors"""
