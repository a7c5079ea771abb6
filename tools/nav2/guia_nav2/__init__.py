"""guia-nav2: the seed's map format to and from Nav2's map_server files (issue 19)."""
