"""``python -m imagine_phys.cli``: the same as the ``imagine-phys`` console script."""

import sys

from imagine_phys.cli import main

sys.exit(main())
