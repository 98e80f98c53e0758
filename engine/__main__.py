from stratapose.cli import main

raise SystemExit(main())
