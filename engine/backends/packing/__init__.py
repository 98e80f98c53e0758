"""backends.packing"""
