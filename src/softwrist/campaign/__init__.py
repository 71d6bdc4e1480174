"""Campaigns: Monte Carlo runs and parameter sweeps of closed-loop simulations on Dask.

``spec`` (parse and validate a TOML spec) -> ``sampling`` (the runs, lazily, with stable ids)
-> ``runs`` (one run on a worker: its Case and its row) -> ``results`` (Parquet part files)
-> ``runner`` (the Dask client loop, resume) -> ``report`` (markdown and figures). It sits
above ``simulation`` with ``io`` and ``viz``; see docs/campaign.md.
"""
