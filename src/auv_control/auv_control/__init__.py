"""Dynamics controllers: sliding-mode control with input-saturation compensation, and the PID baseline."""
