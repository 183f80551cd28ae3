"""The MuJoCo simulation of collar screwing: the embedded default data source."""
