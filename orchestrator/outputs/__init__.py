"""For people: the figures of a run and of the studies (matplotlib Figure objects, no global backend), the
reports (every sentence computed from the numbers), and the block diagram of a system."""
