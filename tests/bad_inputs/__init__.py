"""The bad-input registry: every case the suite tries, and the document made from it.

`cases.py` defines `Case` and the registry; each other module of this package contributes the
cases of one area by calling `register(...)` at import. `all_cases()` imports them all, so a
new area is a new module here. `tests/test_bad_inputs.py` runs every case; the command
`python docs/make_bad_inputs.py` runs them again and writes `docs/bad_inputs.md`.
"""
