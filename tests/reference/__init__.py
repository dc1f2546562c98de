"""Published values the tests compare against, each with its paper and equation (issue 12).

The library keeps its own transcription of what it needs to reproduce the paper
(``supercav.jobs.printed``); these are the tests' independent copies, so that a test of a printed value
does not check the library against itself.
"""
