# tests of avatars/: glTF/VRM loading, procedural avatars, posing
