"""Many episodes and what they add up to: batch runs, results, tables, reports and the command line."""
