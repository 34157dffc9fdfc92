"""What comes in and goes out: files written atomically and read strictly (npz, JSON, CSV), and
the limits every number from a user is checked against."""
