# firmware: tribors-cell, the fixed-memory recognition loop (added by the cell-service issue).
