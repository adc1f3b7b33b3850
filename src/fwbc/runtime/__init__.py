"""The hierarchical 200 Hz / 15 Hz loop (`loop.ControlLoop`), its actors, observation builder,
chunk execution and episode log; whole episodes (`episode`), collection, recording and the task env."""
