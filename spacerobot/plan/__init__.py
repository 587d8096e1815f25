"""Reference planners: reaction-null-space (RNS) and reactionless capture."""
