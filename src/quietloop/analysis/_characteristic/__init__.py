"""The characteristic function of a loop: its exact quasi-polynomial, its rightmost roots, its
value sets over the box and the zero exclusion behind the certificate.
"""
