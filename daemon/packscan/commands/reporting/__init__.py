"""The batch report behind ``packscan report``: what it says (:mod:`.batch`), as a
document (:mod:`.document`), drawn as PDF (:mod:`.pdf`) or HTML (:mod:`.html`)."""
