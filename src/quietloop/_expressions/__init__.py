"""The expression language of physical parameters: parsing, evaluation, derivatives."""

# names the other packages use (their face of this package)
from ._expressions import (  # noqa: F401
    Expression,
    Polynomial,
    Rational,
    bernstein_monomial,
    is_identifier,
    polynomial_degrees,
    polynomial_product,
    polynomial_range,
    polynomial_shift,
)
