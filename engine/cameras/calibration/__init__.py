"""cameras.calibration"""
