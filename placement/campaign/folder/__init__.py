"""The output folder: atomic writes, the folder rules, checkpoints and the lock.

``outputs`` (atomic writes, what a folder may hold, versioned and checksummed checkpoints)
and ``lock`` (the fcntl lock that keeps two runs out of one folder).

Imports nothing else of the campaign.
"""
