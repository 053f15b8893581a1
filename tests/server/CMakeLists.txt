# Tests for server/.
