"""Where a run's results go besides the JSON records: the Rerun recording (:mod:`.recording`),
the matplotlib figure (:mod:`.figure`), one palette for both (:mod:`.palette`)."""
