"""Questions over many runs: robots a workspace needs (Section 4.1, :mod:`.estimate`) and a
scene's figures over seeds (Section 4, :mod:`.stats`)."""
