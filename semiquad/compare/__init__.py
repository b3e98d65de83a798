"""The comparative study of controllers (``semiquad compare``): :mod:`semiquad.compare.study` measures,
:mod:`semiquad.compare.report` writes the table and the figures."""
