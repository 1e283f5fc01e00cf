"""mppidock.sim"""
