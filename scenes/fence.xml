<!-- A chain-link fence between a spot light and a wall: a thin plane alpha-tested by a
     mask BSDF whose opacity is textures/fence_opacity.png (64 x 64, 2-texel wires on an
     8-texel period, written by scripts/make_textures.py), tiled 4 x 2 over the fence by
     to_uv. The camera sees the ground and the wall through the holes, and the light
     casts the lattice's shadow on both: the classic alpha-tested hard case (a shadow
     map stores one depth per texel, so a lattice finer than the map's texels comes
     out as mush or vanishes). Written for shadowcheck. -->
<scene version="3.0.0">
    <sensor type="perspective" id="camera">
        <float name="fov" value="55"/>
        <float name="near_clip" value="0.1"/>
        <float name="far_clip" value="50"/>
        <transform name="to_world">
            <lookat origin="3.2, 1.8, 4.2" target="0, 0.8, -0.4" up="0, 1, 0"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="320"/>
            <integer name="height" value="240"/>
        </film>
    </sensor>

    <emitter type="spot" id="lamp">
        <transform name="to_world">
            <lookat origin="1.5, 3.0, 3.5" target="0, 0.6, -1.0" up="0, 1, 0"/>
        </transform>
        <float name="cutoff_angle" value="40"/>
        <rgb name="intensity" value="40"/>
    </emitter>

    <shape type="rectangle" id="ground">
        <transform name="to_world">
            <scale value="4"/>
            <rotate x="1" angle="-90"/>
        </transform>
    </shape>

    <shape type="rectangle" id="wall">
        <transform name="to_world">
            <scale x="4" y="2"/>
            <translate y="2" z="-2"/>
        </transform>
    </shape>

    <shape type="rectangle" id="fence">
        <transform name="to_world">
            <scale x="1.6" y="0.8"/>
            <translate y="0.85" z="-0.2"/>
        </transform>
        <bsdf type="mask">
            <texture type="bitmap" name="opacity">
                <string name="filename" value="textures/fence_opacity.png"/>
                <boolean name="raw" value="true"/>
                <string name="filter_type" value="nearest"/>
                <transform name="to_uv">
                    <scale x="4" y="2"/>
                </transform>
            </texture>
            <bsdf type="diffuse"/>
        </bsdf>
    </shape>
</scene>
