# Tests for model/checkpoint.
