"""mppidock.perception"""
