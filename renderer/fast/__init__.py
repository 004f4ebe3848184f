"""Fast paths of the algorithms beside them in renderer/: vector helpers, the banded depth buffer, coverage masks on vectors. Each is tested to the bit against the algorithm it speeds up."""
