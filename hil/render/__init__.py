"""The synthetic camera: perspective rendering of the venue and its people, with ground truth."""
