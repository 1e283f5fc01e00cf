"""mppidock.evaluation"""
