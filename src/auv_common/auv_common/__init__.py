"""Shared pieces of the auv-pathfollow graph: the topic/frame contract, conversions, parameter handling."""
