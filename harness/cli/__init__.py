"""The command line's parts: option parsing (:mod:`.options`) and one handler per command, by wing (:mod:`.running`,
:mod:`.analysing`); :mod:`harness.__main__` tables them."""
