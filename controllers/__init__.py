"""Classical controllers for decentral, registered through the ``decentral.controllers``
entry points exactly like a third-party plug-in."""
