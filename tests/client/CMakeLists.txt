# Tests for client/.
