"""backends.reference"""
