"""Converters from the datasets users bring (inD/rounD, highD, NGSIM, SMARTS histories, lanelet2 maps)
into conplan recordings. Each converter lives in its own module and imports its heavy dependencies
(lanelet2, sumolib) only when it runs.
"""
