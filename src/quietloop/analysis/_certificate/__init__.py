"""Every verdict on stability: the certificate over the box (margin, decay rate, witness), the one
stability verdict of a loop, certified design margins and intervals, the search for an unstable
member, the ideal loop's polynomial.
"""
