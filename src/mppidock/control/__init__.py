"""mppidock.control"""
