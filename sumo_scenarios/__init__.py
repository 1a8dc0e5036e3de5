"""The world as data: logs, recordings, scenarios, road maps and the geometry every layer shares.

No libsumo here; building nets may call SUMO's programs (netconvert, sumo) as subprocesses.
"""
