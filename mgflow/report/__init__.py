"""Tables, JSON and CSV writers."""
