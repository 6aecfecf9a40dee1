"""Studies of many plans at once on dask: batches of problems, flight envelopes, machine what-ifs."""
