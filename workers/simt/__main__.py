from simt.cli import main

raise SystemExit(main())
