"""Figure functions of the book, one per figure, reading saved stage outputs only."""
