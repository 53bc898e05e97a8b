"""Built-in pedestrian strategies, each a plug-in registered through pedsimkit's entry points."""
