"""mppidock.world"""
