"""The simulated world: venue, obstacles, walking people and differential-drive robots."""
